"""Reports: metrics, tables and figures; one module per kind of input (see commands/report.py)."""
