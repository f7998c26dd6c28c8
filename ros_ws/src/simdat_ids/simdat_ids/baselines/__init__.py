"""Published detectors to compare against, as plug-ins (:mod:`simdat_ids.plugins.interface`):
inter-arrival times after Song, Kim & Kim (ICOIN 2016) and id entropy after Müter & Asaj
(IEEE IV 2011)."""
