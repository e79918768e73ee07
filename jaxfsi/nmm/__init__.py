"""The Numerical Manifold Method solid (paper section 3): covers, simplex integration,
elasticity, implicit dynamics."""
