"""Scenario files: the declarative schema and its one-line errors (schema.py), parsing a scenario (parse.py), its
generated documentation (schema_doc.py), and building a runnable flight from it and its airframe (build.py)."""
