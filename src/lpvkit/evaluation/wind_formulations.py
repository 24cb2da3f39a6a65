"""The wind study's formulations by name (`lpvkit.evaluation.wind_study`), light enough for the command line."""

FORMULATIONS: dict[str, str] = {
    "paper": "psi at w = 0, reduced on calm Pi; wind only through B_w(x, u, 0) (the paper's)",
    "windy-fit": "psi at w = 0, reduced on the windy descents' (x, u): the paper's model fitted on windy data",
    "scheduled": "theta = psi(x, u, w) with the B_w entries in Gamma, reduced on windy Pi (wind known or estimated)",
}
"""The reduced formulations, each fitted by every method of the study."""
EXACT = "exact-w0"
"""The row of the unreduced embedding scheduled at w = 0 (f₀): the paper's formulation without reduction."""
DESCRIPTIONS: dict[str, str] = {**FORMULATIONS, EXACT: "the exact embedding scheduled at w = 0, not reduced"}
"""Every row's formulation, the unreduced one included."""
