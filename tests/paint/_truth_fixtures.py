"""Truth BRDFs with published parameters for tests: rows copied from data/merl_fits (see
server/paint/truth/merl_params.py for the citations), so tests run without ../shared."""

from server.paint.truth import MerlABC, MerlSGD

# merl_abc_low2012_paints.csv, silver-metallic-paint
SAMPLE_ABC = MerlABC("silver-metallic-paint", (0.000342, 2.5e-05, 0.002221), (2.419921, 2.373467, 2.319122), 58.200935, 1.718832, 9.073233)
# merl_sgd_bagher2012_paints.csv, blue-metallic-paint
SAMPLE_SGD = MerlSGD(
    "blue-metallic-paint",
    {
        "rhoD": (0.00390446, 0.00337319, 0.00848198),
        "rhoS": (0.0706771, 0.0415082, 0.104423),
        "alpha": (0.155564, 0.139, 0.15088),
        "p": (1.01719, 1.02602, 1.16153),
        "f0": (0.149347, 0.153181, 1.87241e-14),
        "f1": (-0.487331, -0.76557, -1.0),
        "kap": (4.4222, 4.59265, 3.93929),
        "lambda": (2.54345, 2.33884, 2.24405),
        "c": (6.04906e-08, 5.81858e-08, 1.2419e-07),
        "k": (23.9533, 25.0641, 24.6856),
        "theta0": (-0.34053, -0.294595, -0.258117),
    },
)
