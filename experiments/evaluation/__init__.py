"""Evaluation: scenario sets, the episode runner (serial, local processes or Ray), metrics,
reports (markdown and HTML), the evaluate command and the shared command-line helpers.
"""
