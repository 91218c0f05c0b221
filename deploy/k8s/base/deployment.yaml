# One Lensroom session (a case) as one pod: lensroom-serve on its config, its journal and shader
# cache on a volume of their own, a GPU, probes on the server's own port.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: lensroom
  labels:
    app.kubernetes.io/name: lensroom
spec:
  replicas: 1            # one process owns a session; a second would be a second session
  strategy:
    type: Recreate       # never two pods on one journal
  selector:
    matchLabels:
      app.kubernetes.io/name: lensroom
  template:
    metadata:
      labels:
        app.kubernetes.io/name: lensroom
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8610"
        prometheus.io/path: /metrics
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      terminationGracePeriodSeconds: 60   # SIGTERM: the journal is synced, a snapshot written
      containers:
        - name: lensroom
          image: lensroom:0.1.0
          imagePullPolicy: IfNotPresent
          args: ["--config", "/etc/lensroom/case.json"]
          env:
            - name: MESA_SHADER_CACHE_DIR
              value: /var/lib/lensroom/shader-cache
          ports:
            - name: http
              containerPort: 8610
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              memory: 8Gi
              nvidia.com/gpu: 1
          # The port opens at once; /readyz stays 503 while a large study loads.
          startupProbe:
            httpGet: {path: /healthz, port: http}
            periodSeconds: 5
            failureThreshold: 60
          livenessProbe:
            httpGet: {path: /healthz, port: http}
            periodSeconds: 10
            failureThreshold: 3
          readinessProbe:
            httpGet: {path: /readyz, port: http}
            periodSeconds: 5
            failureThreshold: 2
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: config
              mountPath: /etc/lensroom
              readOnly: true
            - name: state
              mountPath: /var/lib/lensroom
            - name: studies
              mountPath: /srv/lensroom/studies
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: config
          secret:
            secretName: lensroom-config   # case.json holds the users' tokens (or their digests)
            defaultMode: 0400
        - name: state
          persistentVolumeClaim:
            claimName: lensroom-state
        - name: studies            # the volumes the case's scene names, shared by every case
          persistentVolumeClaim:
            claimName: lensroom-studies
            readOnly: true
        - name: tmp
          emptyDir: {}
