"""Stage 5, processing: period averaging, zero-phase low-pass filtering, derivatives."""

__all__: list[str] = []
