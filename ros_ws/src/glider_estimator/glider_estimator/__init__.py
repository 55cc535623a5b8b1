"""State observer for the underwater glider."""
