"""numpy reference implementations, one module per shader family; the tests compare against these."""
