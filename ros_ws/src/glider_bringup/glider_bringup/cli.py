"""What the glider_bringup command-line tools share."""

import argparse
import sys


class ArgumentParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (``PROG: error: ...``) and exit
    status 2, without argparse's usage block."""

    def error(self, message):
        print(f'{self.prog}: error: {message}', file=sys.stderr)
        sys.exit(2)
