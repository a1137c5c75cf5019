"""Tools built on the core and the nodes: the demo, the paper's reproduction, the docs."""
