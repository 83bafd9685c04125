"""Sub-commands of ``helideck``; each module registers one (see ``daemon.cli``)."""
