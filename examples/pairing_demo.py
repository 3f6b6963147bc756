"""The Rendezvous demo (README's first command), in the form the project has reached so far.

The full simulated pickup (a simulated scene, phone processes streaming over Zenoh, a vehicle
process deciding who the rider is) comes with the phone SDK, receiver, simulator and matcher. Until
then this demo shows the wire contract that both sides speak: it decodes every golden vector,
checks that each re-encodes byte for byte, and prints what each message costs on the wire.
"""

from __future__ import annotations

import sys

from shared_proto import vectors


def main() -> int:
    print(__doc__.strip().splitlines()[0])
    print("Wire contract (package rendezvous.v1), golden vectors in shared_proto/vectors/:")
    for vector in vectors.load():
        print(f"  {vector.name:30s} {vector.message_type:32s} {len(vector.encoded):4d} bytes")
    problems = vectors.check()
    for problem in problems:
        print(f"  PROBLEM {problem}")
    print("all vectors decode and re-encode byte for byte" if not problems else f"{len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
