"""``python -m phone_sdk``: the phone SDK's command line (``replay``, ``ride-key``)."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in {"-h", "--help"}:
        print("usage: python -m phone_sdk replay FILE --ride RIDE --vehicle-key KEY --ride-key FILE --ticket TICKET [options]\n"
              "       python -m phone_sdk ride-key --out FILE\n\n"
              "commands:\n  replay    stream a recording (CSV or TyRex folder) as a live phone, sealed for one vehicle\n"
              "  ride-key  make a fresh per-ride key file (0600) and print the public key the booking signs a ticket for\n\n"
              "python -m phone_sdk replay --help lists the options.")
        return 0 if argv else 2
    if argv[0] == "replay":
        from phone_sdk.replay import main as replay

        return replay(argv[1:])
    if argv[0] == "ride-key":
        from phone_sdk.replay import ride_key_main

        return ride_key_main(argv[1:])
    print(f"unknown command {argv[0]!r}; try: python -m phone_sdk --help", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
