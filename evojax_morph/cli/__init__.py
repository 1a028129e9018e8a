"""The command lines: ``main`` (``python -m evojax_morph COMMAND``) dispatches to one module
per command (``train``, ``render``, ``report``, ``mjcf``, ``archive``: pack and unpack), each
with its parser built by ``command.Parser`` and its errors said by ``command.fail``;
``help`` is train's ``--help`` and ``--help-all``, ``ctrl_c`` its Ctrl-C."""
