"""The action layers: the paper's projection of a normalized action onto a physical one, and the
feasible and solved layers after it."""
