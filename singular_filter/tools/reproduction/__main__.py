from singular_filter.tools.reproduction.cli import main

raise SystemExit(main())
