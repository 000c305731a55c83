"""The experiments' results: the methods and their colours, the folder layouts, reading runs,
tables, figures, beam maps and the reports."""
