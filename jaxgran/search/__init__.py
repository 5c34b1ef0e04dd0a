"""Searches over materials: NSGA-II (`nsga2`)."""
