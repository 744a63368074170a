"""sakuga_render: cut-out character rendering with Japanese limited-animation timing."""

__version__ = "0.1.0"
