from ism_lab.cli import main

raise SystemExit(main())
