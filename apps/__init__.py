"""Command-line programs (sipcc-grasp, sipcc-view, table1, demo): thin mains over the library."""
