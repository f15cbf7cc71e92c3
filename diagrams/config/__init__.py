"""Scenario configuration: the schema (a dataclass tree), its loading from YAML, checking,
and the field-path language of overrides and campaigns."""
