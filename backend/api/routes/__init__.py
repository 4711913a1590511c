"""One router per resource; each route loads, refuses, changes, commits once, answers."""
