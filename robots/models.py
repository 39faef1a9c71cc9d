"""Models of this app (see ARCHITECTURE.md)."""
