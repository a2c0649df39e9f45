"""hrc — teach, learn and replay skills for physical human-robot collaboration."""

__version__ = "0.1.0"
