"""The studies built on the engine: benchmarks against published values (bench), run time
against error (workprecision), stability stress maps (stress), the paper's geometry
calibration (calibration), reports and pictures of runs (report, pictures). They use the
engine through the API a user's script would (fsi_contact.api, the command line, run
folders); the engine never imports them."""
