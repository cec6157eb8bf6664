"""`piston-vib report`: a run as one self-contained HTML page (runs.py: what it shows; page.py: the HTML)."""
