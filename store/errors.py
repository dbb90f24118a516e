"""The store's one error type."""


class StoreError(ValueError):
    """The store cannot be used for this run: message names the URL and why."""
