"""The reference trajectory generator of Chapter 3 (``tenscli plan``)."""
