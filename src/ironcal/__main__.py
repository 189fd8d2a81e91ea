"""``python -m ironcal``: the command line; Ctrl-C while it starts exits 130 with one line, as later."""

try:
    from ironcal.cli import main
except KeyboardInterrupt:  # before the command line could catch it itself
    import sys

    print("ironcal: interrupted", file=sys.stderr)
    raise SystemExit(130) from None

raise SystemExit(main())
