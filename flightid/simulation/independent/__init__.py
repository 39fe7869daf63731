"""Independent flight simulators: their own equations of motion, integrated by scipy, sharing no
computation with the rest of flightid, so that a record they write tests the data contract and
the estimators rather than flightid's own models (the tests' and the tools' generators).

- ``lateral``: a business jet's lateral-directional motion (``independent_record``), with lever
  arms, a prescribed pitch rate and side gusts; input builders and a plain CSV/JSON writer.
- ``longitudinal``: a light jet's longitudinal motion (``independent_longitudinal_record``),
  with thrust, lever arms and only longitudinal channels.
- ``transport``: a twin-turboprop transport in six degrees of freedom with its own fixed-step
  integrator, surface actuators with rate limits, a nose-boom vane with its own dynamics,
  coloured sensor noise, two small unmodelled terms, held or interpolated inputs.

The lateral and longitudinal records are noiseless; a caller adds the test's noise
(``flightid.noise.add_noise``). The transport adds its own coloured noise (``noise_pct``).
"""
