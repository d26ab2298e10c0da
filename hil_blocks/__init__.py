"""rollerrig software, sensor and actuator blocks of the HIL loop (pure numpy/scipy, no Exudyn)."""
