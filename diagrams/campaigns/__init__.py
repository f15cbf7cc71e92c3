"""Campaigns: many runs of one scenario with fields varied (schema, expansion, runner, results
store, report, figures), and the isolation study. The shipped campaign files sit here as YAML."""
