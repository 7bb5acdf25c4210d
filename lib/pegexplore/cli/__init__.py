"""All of the ``pegexplore`` command line: the console script (:mod:`.main`), the
:class:`~.command.Command` each subcommand is (:mod:`.command`), and the subcommands' options
and printing, one module per package they drive (:mod:`.bench`, :mod:`.ddpg`, :mod:`.envs`,
:mod:`.experiments`, :mod:`.explore`, :mod:`.robot_log`, :mod:`.workbook`). The domain code
never imports this package; it raises :class:`pegexplore.errors.UserError` for bad input."""
