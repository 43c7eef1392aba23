"""Analyses on a result's samples, without simulating again: statistics and confidence
bounds (`stats`), sensitivity indices (`sensitivity`), Allan deviation (`allan`), and the
navigation statistics CEP, DRMS and the CEP rate (`navigation`)."""
