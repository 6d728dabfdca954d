<?xml version="1.0"?>
<!DOCTYPE spec PUBLIC "SPI Cue  Specification Language" "http://localhost:8080/spcue/dtd/cjsl-1.15.dtd">
<spec>
  <facility>local</facility>
  <show>testing</show>
  <shot>default</shot>
  <user>render</user>
  <job name="rigidseg-cat">
    <paused>False</paused>
    <priority>1</priority>
    <maxretries>2</maxretries>
    <autoeat>False</autoeat>
    <env/>
    <layers>
      <layer name="map" type="Render">
        <cmd>/opt/rigidseg/bin/rigidseg map '/shots/cat/cat walk.pc2' --mesh /shots/cat/cat-reference.obj '--frames=#FRAME_START#-#FRAME_END#' --within=1-100 --threads 2 -o '/farm/jobs/cat/partials/chunk-#FRAME_START#.rsp' --quiet</cmd>
        <range>1-100</range>
        <chunk>30</chunk>
        <env/>
        <services>
          <service>shell</service>
        </services>
        <outputs/>
      </layer>
      <layer name="reduce" type="Util">
        <cmd>/opt/rigidseg/bin/rigidseg reduce /farm/jobs/cat/partials --mesh /shots/cat/cat-reference.obj --frames=1-100 -o /farm/jobs/cat/result</cmd>
        <range>1</range>
        <chunk>1</chunk>
        <env/>
        <services>
          <service>shell</service>
        </services>
        <outputs/>
      </layer>
    </layers>
  </job>
  <depends>
    <depend type="LAYER_ON_LAYER" anyframe="False">
      <depjob>rigidseg-cat</depjob>
      <deplayer>reduce</deplayer>
      <onjob>rigidseg-cat</onjob>
      <onlayer>map</onlayer>
    </depend>
  </depends>
</spec>
