"""Built-in blocks. Each module is one block family; every block registers through the
``rattle.blocks`` entry-point group like a third-party plugin."""
