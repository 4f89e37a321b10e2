"""``python -m umr_robosuite record|robot ...``: the recorder and the robot-side client."""

import argparse
import sys


def main(argv=None):
    parser = argparse.ArgumentParser(prog="umr_robosuite")
    commands = parser.add_subparsers(dest="command", required=True)
    from . import record, robot

    record.add_arguments(commands.add_parser("record", help="record scripted demonstrations"))
    robot.add_arguments(commands.add_parser("robot", help="be the robot behind umr robot"))
    args = parser.parse_args(argv)
    try:
        if args.command == "record":
            return record.main(args)
        return robot.main(args)
    except KeyboardInterrupt:
        return 130
    except Exception as error:  # a clear one-line error, never a traceback for bad input
        print(f"umr_robosuite {args.command}: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
