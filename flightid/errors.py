"""The one error type users see: a one-line message naming the problem in their input."""


class FlightIDError(ValueError):
    """Bad input or an impossible request.

    The CLI prints ``flightid: error: <message>`` and exits with code 2; the message is
    always one line and names the channel, file, row or condition at fault.
    """

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))
