from vrc.cli import main

raise SystemExit(main())
