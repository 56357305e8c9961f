"""Optimisers: the variation operators and the MOEA back ends behind one interface."""
