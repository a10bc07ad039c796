"""Inputs of the multimodal controller: what turns frames, pointers, webcams and speech into symbols.

:mod:`.quantise` labels video frames and maps pointer positions to sectors,
:mod:`.mfcc` computes speech features, :mod:`.codebook` quantises them into
audio classes (one voting rule, batch and live), :mod:`.audio` pairs speech
with landmark tracks for face models, and :mod:`.live` holds the
per-session symbolisers the viewer feeds.
"""
