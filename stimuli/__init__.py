"""Stimuli: rcssserver logs -> game model -> attack sequences -> motion -> frames -> video."""
