"""PURE: answer aggregation and quality statistics (no Django imports).

Majority vote, Dawid–Skene worker-skill estimation, the Wilson score interval and
spam signals live here, so that HITs and the game share one implementation.
"""
