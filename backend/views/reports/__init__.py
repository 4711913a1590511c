"""Reports and exports of fitting sessions.

- `data`: what a report shows, gathered from storage (`session_report`, `patient_report`);
- `session_pdf`, `patient_pdf`: the PDFs a clinician files (A4, real text, vector plots);
- `figures`: their plots (matplotlib), `layout`: their page (reportlab);
- `export`: a session's raw iterations as CSV and JSON;
- `cli`: ``synergyfit report``.

The routes are in `backend.api.routes.reports`.
"""
