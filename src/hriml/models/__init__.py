"""torch nn.Modules only (no training logic)."""
