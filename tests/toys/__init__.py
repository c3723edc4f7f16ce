"""Toy components added from outside the package: each shows how little it takes to add one."""
