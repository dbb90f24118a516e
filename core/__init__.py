"""What every layer shares: the problem definition and its loading, YAML config helpers, progress lines, the
record schema of a solution and a batch, and the metrics on costate space. Imports nothing of the project."""
