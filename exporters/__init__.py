"""Writers that print tamodel's model network in other tools' languages (UPPAAL, Promela)."""
