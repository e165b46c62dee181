"""Drake systems of vservo: the papers' equations as functions, and thin LeafSystems."""
