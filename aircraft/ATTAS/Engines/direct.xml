<?xml version="1.0"?>
<!-- Thrust applied directly along the engine axis (the turbine computes it). -->
<direct name="Direct">
</direct>
