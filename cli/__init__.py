"""The ``rodpump`` command line: the application layer over the core, service and worker."""
