"""Environment implementations; import them through their versioned modules (``*_v0``)."""
