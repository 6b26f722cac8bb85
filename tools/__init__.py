"""Tools that are not the service: benchmarks and their report writer, plotting (matplotlib, the
``plot`` extra, imported only for ``--plot``), synthetic maps for tests and benchmarks, and the
container smoke test's checks."""
