"""An example third-party mpsph plugin package (docs/plugins.md walks through it)."""
