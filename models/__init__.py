"""Pure computation on arrays and tensors: no files, no HTTP, no queue (see DESIGN.md)."""
