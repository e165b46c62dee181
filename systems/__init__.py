"""Drake systems of vservo: the papers' equations as plain functions, and thin LeafSystems over them."""
