"""Math of motion: pure numpy/scipy, no I/O, no clocks, no devices."""
