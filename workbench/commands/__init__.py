"""The ``workbench`` command line, one module per sub-command.

:mod:`~workbench.commands.main` holds the top-level parser, the list of command modules and the
error handling; each command module (``validate``, ``run``, ``info``, ``view``, ``replay``,
``compare_estimators``, ``matrix``, ``compare``, ``design``, ``check``, ``reproduce``, ``sweep``,
``tune``, ``bench``) declares its options (``add_parser``), calls the library and prints.
:mod:`~workbench.commands._options` holds the options several commands share. Library code never
imports this package: the command line depends on the library, not the other way round.
"""
