"""Pre-impact planning, impact analysis and impact simulation for planar space robots."""
