"""``python -m glider_bag COMMAND [ARG ...]``: the bag tools, one subcommand each.

Each entry of :data:`SUBCOMMANDS` names the module whose ``main(argv) -> int`` runs the
subcommand with the arguments after its name; the exit status is what it returns.
"""

import importlib
import sys

PROG = 'python -m glider_bag'
#: Subcommand -> module with ``main(argv) -> int``.
SUBCOMMANDS = {
    'repair': 'glider_bag.repair',
    'import-slocum': 'glider_bag.slocum_import',
}


def usage() -> str:
    return f'usage: {PROG} {{{",".join(SUBCOMMANDS)}}} [ARG ...] (COMMAND --help for its own)'


def main(argv=None) -> int:
    """Dispatch to a subcommand; returns the exit status (2 for a bad command line)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ('-h', '--help'):
        print(usage(), file=sys.stderr if not argv else sys.stdout)
        return 2 if not argv else 0
    name, rest = argv[0], argv[1:]
    module = SUBCOMMANDS.get(name)
    if module is None:
        print(f"{PROG}: error: unknown command '{name}' ({usage()})", file=sys.stderr)
        return 2
    return importlib.import_module(module).main(rest)


if __name__ == '__main__':
    sys.exit(main())
